"""wayfinder ground station: mission files, geodesy, timed-mission conversion, MAVLink GCS side, CLI."""
