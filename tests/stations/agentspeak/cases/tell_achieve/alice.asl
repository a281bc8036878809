!start.
+!start <-
    .send(bob, tell, fact(1));
    .send(bob, tell, fact(2));
    .send(bob, untell, fact(1));
    .send(bob, achieve, greet("hi"));
    .send(bob, achieve, long);
    .send(bob, unachieve, long).
+thanks[source(S)] <- .print("thanks from ", S).
