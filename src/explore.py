"""Explore a trained run in the browser (``conf/explore.yaml``).

    python src/explore.py ckpt_path=<run>/checkpoints/<x>.ckpt

Serves a local web page (``explore.host``/``explore.port``, localhost by default) where band
and per-eigenvalue sliders edit a test shape's spectrum and every move decodes D(π(μ)).
See conf/explore.yaml and spec2shape.explorer.
"""

from spec2shape.cli import hydra_task


def work(cfg) -> None:
    from spec2shape.explorer.run import serve

    serve(cfg)


main = hydra_task(__file__, "explore", work)

if __name__ == "__main__":
    main()
