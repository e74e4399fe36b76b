"""Evaluate a trained run: ``python src/eval.py ckpt_path=<run>/checkpoints/<x>.ckpt [data=…]``.

Restores the model from the checkpoint and the data config from the training run's
``.hydra/config.yaml`` (unless ``data=…`` is given), runs ``trainer.test`` with the
evaluation callbacks (``conf/callbacks/evaluation.yaml``: Table 1, Fig. 11 curves) and writes
everything to a fresh ``outputs/eval/runs/<time>/`` directory. See conf/eval.yaml.
"""

from spec2shape.cli import hydra_task


def work(cfg) -> None:
    from spec2shape.evaluate import evaluate

    evaluate(cfg)


main = hydra_task(__file__, "eval", work)

if __name__ == "__main__":
    main()
