// The asker of the cross-process transport test: every performative, and a send to a dead agent.
!start.

+!start <-
    .send(bob, tell, fact(1));
    .send(bob, tell, [fact(2), fact(3)]);
    .send(bob, untell, fact(2));
    .send(bob, achieve, greet(world));
    .send(bob, askOne, price(apple, P), A1);
    .print("askOne ", A1);
    .send(bob, askOne, price(kiwi, _), A2);
    .print("askOne missing ", A2);
    .send(bob, askOne, stock(apple, _), A3);
    .print("askOne by plan ", A3);
    .send(bob, askAll, price(_, _), A4);
    .print("askAll ", A4);
    .send(bob, askAll, price(kiwi, _), A5);
    .print("askAll none ", A5);
    .send(bob, tellHow, "+!shout(X) <- .print(\"SHOUT \", X).");
    .send(bob, achieve, shout(loud));
    .send(bob, tellHow, {@quiet +!whisper(X) <- .print("whisper ", X)});
    .send(bob, askHow, {+!whisper(_)}, H1);
    .print("askHow ", H1);
    .send(bob, untellHow, quiet);
    .send(bob, askHow, {+!whisper(_)}, H2);
    .print("askHow after untellHow ", H2);
    .send(bob, achieve, hold);
    .send(bob, unachieve, hold);
    .broadcast(tell, news(1));
    .send(bob, achieve, report);
    .wait({+reported[source(bob)]});
    !dead.

+!dead <- .send(carol, tell, hi); .print("not reached").
-!dead[error_msg(M)] <- .print("send to carol failed: ", M); .print("done").
+news(N)[source(S)] <- .print("news ", N, " from ", S).
