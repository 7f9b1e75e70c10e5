"""Example missions shipped with wayfinder (QGroundControl .plan and QGC WPL 110 files; see README.md)."""
