+hello[source(S)] <- .print("hello from ", S).
