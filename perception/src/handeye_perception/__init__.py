"""Perceivers of handeye-hal: they turn camera frames into declared features."""
