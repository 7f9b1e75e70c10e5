"""wayfinder simulated vehicle: a point-mass fixed-wing that speaks MAVLink like a real autopilot."""
