// The answerer of the cross-process transport test.
price(apple, 3).
price(pear, 5)[fresh].

+fact(X)[source(S)] <- .print("told fact ", X, " by ", S).
-fact(X)[source(S)] <- .print("untold fact ", X, " by ", S).
+news(N)[source(S)] <- .print("news ", N, " from ", S).
+!greet(X)[source(S)] <- .print("greeting ", X, " from ", S).
+?stock(F, N) <- N = 7.
+!hold <- .wait({+release}); .print("released").
+!report[source(S)] <-
    if (.desire(hold)) { .print("still holding") } else { .print("not holding") };
    .findall(X, fact(X), L);
    .print("facts ", L);
    .send(S, tell, reported).
