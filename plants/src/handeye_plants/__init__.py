"""Simulated plants for handeye-hal, registered under the ``handeye_hal.plants`` group."""
