// source(self) is added automatically; annotations match as a subset
p(1)[certain].
!start.
+!start <-
    ?p(1)[source(S)]; .print("source ", S);
    ?p(X)[certain]; .print("certain ", X);
    +q(2)[a, b];
    ?q(2)[b]; .print("subset ok");
    .findall(A, q(2)[A], As); .print(As);
    +q(2)[c];
    .findall(A, q(2)[A], As2); .print(As2);
    if (not q(2)[d]) { .print("no d") }.
+q(N)[a] <- .print("+q with a: ", N).
+q(N)[c] <- .print("+q with c: ", N).
