"""PDC-MuJoCo: the library behind the pipeline's stages (stages/*.py, dvc.yaml)."""
