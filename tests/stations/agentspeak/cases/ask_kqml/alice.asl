// askOne/askAll as Jason's kqmlPlans.asl: answers get source(bob); askOne tries bob's own
// beliefs, then beliefs from others, then bob's +?g plans; untell (false) when none answers.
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
