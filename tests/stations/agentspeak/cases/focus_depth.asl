// belief events of a body on its own intention (Jason's intBels=sameFocus): each handler runs
// before the next formula, depth-first when handlers change beliefs in turn; a test goal after
// a handler removed the belief fails. Expected output: Jason 3.3.2's
!start.
+!start <- .print(s1); +a(1); .print(s2); -a(1); .print(s3); ?b(X); .print(s4, X); !t.
+a(N) <- .print(a_in, N); +b(N); .print(a_out, N).
+b(N) <- .print(b_in, N); +c(N); .print(b_out, N).
+c(N) <- .print(c, N).
-a(N) <- .print(minus_a, N); -b(N); .print(minus_a_out).
-b(N) <- .print(minus_b, N); +b(N+10); .print(minus_b_out).
+!t <- +flag; .print(t1); ?flag; .print(never).
+flag <- .print(flag_added); -flag.
-!t[error(E)] <- .print(t_failed, E).
