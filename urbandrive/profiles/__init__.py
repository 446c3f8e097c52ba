"""Settings files of urbandrive's jobs (package data): pipeline.yml, the pipeline's."""
