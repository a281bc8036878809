!start.
+!start <-
    [H | T] = [1, 2, 3]; .print(H, " ", T);
    [A, B | R] = [a, b]; .print(A, B, " ", R);
    .length([x, y, z], N); .print(N);
    .length("hello", SL); .print(SL);
    .nth(1, [a, b, c], E); .print(E);
    .concat([1], [2, 3], [], C); .print(C);
    .concat("ab", "cd", S); .print(S);
    .findall(M, .member(M, [p, q]), Ms); .print(Ms);
    if (.member(q, [p, q])) { .print("member") };
    .sort([c, a, b], Sorted); .print(Sorted);
    !walk([1, 2, 3]).
+!walk([]) <- .print("walked").
+!walk([X | Xs]) <- .print("at ", X); !walk(Xs).
