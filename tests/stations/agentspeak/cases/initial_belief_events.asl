// Jason's addInitialBelsInBB adds the initial beliefs from the last to the first, each at the
// front: the belief base keeps source order, the +b events come last belief first
b(1).
b(2).
b(3).
!show.
+b(X) <- .print("+b(", X, ")").
+!show <- .findall(X, b(X), L); .print(L).
