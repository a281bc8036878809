!start.
+!start <-
    .send(bob, askOne, price(apple, P), A1); .print("askOne: ", A1);
    .send(bob, askOne, price(kiwi, _), A2); .print("askOne none: ", A2);
    .send(bob, askAll, price(_, _), A3); .print("askAll: ", A3);
    .send(bob, askAll, price(kiwi, _), A4); .print("askAll none: ", A4);
    .send(bob, askOne, cheap(C), A5); .print("askOne rule: ", A5);
    .send(bob, askOne, price(pear, X));
    .wait(5); ?price(pear, Y)[source(bob)]; .print("3-arg askOne: the answer became a belief: ", Y).
