!start.
+!start <- +x(1); +x(1); -x(1); -x(1); -+y(1); -+y(2); .print("done").
+x(N) <- .print("+x(", N, ")").
-x(N) <- .print("-x(", N, ")").
+y(N) <- .print("+y(", N, ")").
-y(N) <- .print("-y(", N, ")").
