"""`lowg-study`: run, follow and report a study (placeholder, filled in below)."""


def main(argv=None):
    """Entry point of `lowg-study`."""
    raise SystemExit('lowg-study: not implemented yet')
