"""Files a person opens: episode videos, contact sheets, point-cloud figures, curves."""
