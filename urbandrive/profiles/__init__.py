"""Settings files of urbandrive's jobs (package data): main_job.yml, the main job's."""
