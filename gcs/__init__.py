"""Ground station: mission files (`gcs.missions`) and the `quad-gcs` command line."""
