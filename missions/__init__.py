"""Example missions shipped with wayfinder (QGroundControl .plan files)."""
