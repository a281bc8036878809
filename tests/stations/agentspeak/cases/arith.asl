// Expected output: Jason 3.3.2's
!start.
+!start <-
    X = 2 + 3 * 4 - -1; .print(X);
    Y = (2 + 3) * 4; .print(Y);
    Z = 2 ** 3 ** 2; .print(Z);
    W = -(2 + 1); .print(W);
    .print(17 mod 5, " ", 17 div 5, " ", 1 / 4, " ", 3.0 * 2);
    if (1 < 2 & 2 <= 2 & 3 > 2 & 3 >= 3 & 1 == 1.0 & a \== b) { .print("relations ok") };
    if ("abc" < "abd") { .print("strings compare") };
    p(a, b) =.. L; .print(L);
    T =.. [q, [1, 2], []]; .print(T);
    f(A, g(B)) = f(1, g(2)); .print(A + B, " = ", A + B + 0).
