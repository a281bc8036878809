// a subgoal without a relevant or applicable plan: the -!g plan's bindings reach the caller.
// Expected output: Jason 3.3.2's
!norel.
!noappl.
+!norel <- !j(X); .print(endnorel(X)).
-!j(X)[error(no_relevant)] <- .print(infailj); X = norel.
+!noappl <- !q(1, Y); .print(endnoappl(Y)); !q(2, W); .print(second(W)).
+!q(N, _) : N > 5 <- .print(never).
-!q(N, R)[error(E)] : N == 1 <- R = E.
-!q(N, R)[error(E)] <- R = other(N, E).
