"""binpick common code: messages, the bus, geometry shared by the simulator and the services."""
