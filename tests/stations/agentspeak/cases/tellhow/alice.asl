!start.
+!start <-
    .send(bob, tellHow, "@hello +!hello(N) <- .print(\"hello \", N).");
    .send(bob, achieve, hello(1));
    .wait(5);
    .send(bob, untellHow, hello);
    .send(bob, achieve, hello(2)).
