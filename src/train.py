"""Train a spectral autoencoder: ``python src/train.py [overrides]`` (see conf/train.yaml)."""

from spec2shape.cli import hydra_task


def work(cfg) -> float | None:
    from spec2shape.training import optimized_metric, train

    # The value a sweeper optimises (hparams_search=optuna), None otherwise.
    return optimized_metric(cfg, train(cfg))


main = hydra_task(__file__, "train", work)

if __name__ == "__main__":
    main()
