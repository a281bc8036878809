!start.
+!start <-
    .my_name(N); .print("I am ", N);
    .term2string(f(X, "s", [1]), S); .print(S);
    .term2string(T, "g(1, h)"); .print(T);
    .count(.member(_, [1, 2, 3]), C); .print(C);
    .stopMAS;
    .print("still runs this formula? no").
