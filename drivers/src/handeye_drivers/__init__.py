"""Device drivers for handeye-hal, registered under the ``handeye_hal.drivers`` group."""
