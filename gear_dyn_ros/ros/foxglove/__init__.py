"""The in-node Foxglove WebSocket server: settings, parameters, layout and the spectrum."""
