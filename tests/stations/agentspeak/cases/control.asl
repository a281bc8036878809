!start.
+!start <-
    for (.member(X, [3, 1, 2])) { if (X > 2) { .print(X, " big") } elif (X == 2) { .print(X, " two") } else { .print(X, " small") } };
    +c(0);
    while (c(C) & C < 3) { .print("c=", C); -+c(C + 1) };
    ?c(Final); .print("final ", Final);
    for (v(V)) { .print("never ", V) };
    if (false) { .print("no") };
    .print("end").
