// askOne/askAll as Jason 3's kqmlPlans.asl: a matching belief is answered with its annotations
// but source(self) (kqml::bel_no_source_self), else bob's +?g plans answer askOne; untell
// (false) when none does; the asker adds source(bob), nesting sources already there.
// .send(self, ...) reaches the agent itself, as source(self)
!start.
+!start <-
    .send(bob, askOne, val(X), A); .print("askOne: ", A);
    .send(bob, askOne, computed(Y), B); .print("askOne via +?: ", B);
    .send(bob, askAll, val(_), C); .print("askAll: ", C);
    .send(bob, askOne, val(9), D); .print("askOne none: ", D);
    .send(bob, askOne, val(Z)[k], E); .print("askOne annot: ", E);
    .send(bob, askOne, heard(H), F); .print("askOne from carl: ", F);
    .send(bob, askOne, broken(W), G); .print("askOne +? fails: ", G);
    .send(bob, tell, t(1)[foo]);
    .send(self, tell, me(1));
    .send([bob, carl], achieve, hi);
    .print("end").
+me(X)[source(S)] <- .print("me from ", S).
