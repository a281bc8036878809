!classify([0, 5, 15, 25]).
+!classify([]).
+!classify([X | T]) <-
    if (X == 0) { .print(X, " zero") }
    elif (X < 10) { .print(X, " small") }
    elif (X < 20) { .print(X, " medium") }
    else { .print(X, " large") };
    !classify(T).
