"""Ground station: mission files (`core.mission.files`) and the `quad-gcs` command line."""
