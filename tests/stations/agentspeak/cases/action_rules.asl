// action-rules: a precondition and STRIPS-style effects (+lit adds, -lit removes)
at(r1, t1).
link(t1, t2).
link(t2, t3).
action nav(R, F, T) : at(R, F) & link(F, T) <- -at(R, F); +at(R, T).
!start.
+!start <- !mov(r1, t1, t2); !mov(r1, t2, t3); !mov(r1, t3, t1); ?at(r1, W); .print("r1 at ", W).
+!mov(R, F, T) <- nav(R, F, T); ?at(R, T); .print(R, " moved to ", T).
-!mov(R, F, T)[error(E), error_msg(M)] <- .print("cannot move ", R, " to ", T, ": ", E, ": ", M).
+at(R, P) <- .print("+at(", R, ",", P, ")").
