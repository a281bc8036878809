// initial beliefs in source order; +b adds at the front, +>b at the end
b(1).
b(2).
b(3).
!start.
+!start <-
    .findall(X, b(X), L0); .print(L0);
    +b(0); +>b(4);
    .findall(X, b(X), L1); .print(L1);
    -b(2);
    .findall(X, b(X), L2); .print(L2);
    +b(3);   // already there: no change, no event
    .count(b(_), N); .print(N).
+b(X) : X > 2 <- .print("added ", X).
