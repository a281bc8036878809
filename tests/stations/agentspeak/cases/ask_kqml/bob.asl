val(1)[k].
val(2).
+?computed(X) <- X = 42.
+?broken(X) <- ?nothing(X).
+t(X)[source(S)] <- .findall(A, t(X)[A], L); .print("t ", X, " ", L).
+!hi[source(S)] <- .print("hi from ", S).
