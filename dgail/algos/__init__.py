"""One short file per method, each composing the shared off-policy core and epoch loop."""
