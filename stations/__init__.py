"""Station agents: the AgentSpeak interpreter, the station runtime, device models and PLCs."""
