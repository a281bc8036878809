// belief events inside a recursion: counting handlers run before the next formula, and the
// handlers' own -+ changes run before the handler goes on. Expected output: Jason 3.3.2's
c(0).
d(0).
!loop(0).
+!loop(N) : N < 3 <- .print(a, N); +item(N); .print(b, N); -item(N); .print(c, N); !loop(N+1).
+!loop(N) : c(C) & d(D) <- .print(end, C, D).
+item(X) : c(C) <- .print(plus, X); -+c(C+1); .print(plusafter, X).
-item(X) : d(D) <- .print(minus, X); -+d(D+1); ?d(E); .print(minusafter, X, E).
+c(C) <- .print(cis, C).
-c(C) <- .print(cwas, C).
