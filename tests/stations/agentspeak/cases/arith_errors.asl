// Arithmetic as Jason computes it (doubles): 1/0 is Infinity, 7 mod 0 NaN; `div` by zero
// fails the formula (goal-failure handling applies) and the other intentions go on
!start.
!other.
!ctx.
+!start <- .print(1/0, " ", -1/0, " ", 0/0, " ", 7 mod 0); X = 1/0; .print(X); Y = 7 div 0; .print("not printed ", Y).
-!start[error(E), error_msg(M), code_line(L)] <- .print("start failed at line ", L, ": ", M).
+!other <- .print(other1); .print(7 div 0); .print("not printed").
+!ctx : 1/0 > 1 <- .print("Infinity > 1").
