+hello[source(S)] <- .print("hello from ", S).
+bye[source(S)] <- .print("bye from ", S).
