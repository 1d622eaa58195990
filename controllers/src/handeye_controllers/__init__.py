"""Controllers for handeye-hal, registered under the ``handeye_hal.controllers`` group."""
