// while an atomic intention runs no other intention of this agent is scheduled
!a.
!b.
+!a <- .print(a1); .print(a2); .print(a3).
@crit[atomic] +!b <- .print(b1); .wait(5); .print(b2); !sub; .print(b3).
+!sub <- .print(sub).
