"""The physical robot: S300 telegram codec and driver, Arduino base firmware and host driver."""
