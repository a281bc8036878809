!start.
+!start <- !g(1); .print("after g(1)"); !g(2); .print("after g(2)").
+!g(X) : X > 1 <- .print("g ", X).
-!g(X)[error(no_applicable), code_line(L), code_src(F)] <- .print("no applicable plan for g(", X, ") called at ", F, ":", L).
