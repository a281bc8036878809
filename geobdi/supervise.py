"""Process supervision, re-exported for the CLI and the tests; it is defined in stations.supervise, below the CLI."""

from stations.supervise import (EXIT_SIGTERM, TAIL_LINES, Child, ChildExited, NotReady, ProcessGroup, Terminated,
                                free_port, geobdi_command, port_in_use, terminate_on_sigterm, wait_for_port)

__all__ = ["EXIT_SIGTERM", "TAIL_LINES", "Child", "ChildExited", "NotReady", "ProcessGroup", "Terminated",
           "free_port", "geobdi_command", "port_in_use", "terminate_on_sigterm", "wait_for_port"]
