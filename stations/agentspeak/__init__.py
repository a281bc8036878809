"""AgentSpeak (Jason dialect) interpreter with the paper's action-rules and evaluable predicates.

Pipeline: lexer -> parser (AST) -> plans (compiled ops) -> agent (reasoning cycle) -> stdlib.
See docs/agentspeak.md for the language and the interfaces.
"""

from stations.agentspeak.agent import Agent, Event, Intention
from stations.agentspeak.errors import (AslError, AslEvalError, AslRuntimeError, AslSyntaxError,
                                        Diagnostic, Location, UnknownAgent)
from stations.agentspeak.parser import check_program, parse_program, parse_term
from stations.agentspeak.plans import CompiledProgram, compile_program
from stations.agentspeak.runtime import (MultiAgentSystem, RunResult, RunStatus, VirtualClock,
                                         compile_source, load_program)
from stations.agentspeak.terms import Cons, Expr, PlanTerm, Struct, Var, atom, to_print_str, to_str
from stations.agentspeak.transport import InProcessTransport, Message, Transport

__all__ = [
    "Agent", "Event", "Intention",
    "AslError", "AslEvalError", "AslRuntimeError", "AslSyntaxError", "Diagnostic", "Location", "UnknownAgent",
    "check_program", "parse_program", "parse_term", "CompiledProgram", "compile_program",
    "MultiAgentSystem", "RunResult", "RunStatus", "VirtualClock", "compile_source", "load_program",
    "Cons", "Expr", "PlanTerm", "Struct", "Var", "atom", "to_print_str", "to_str",
    "InProcessTransport", "Message", "Transport",
]
