# No logging beyond the progress bar and results.json.
backend: null
project: srtd-torchrl
