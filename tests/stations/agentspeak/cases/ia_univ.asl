// =.. as Jason 3: [namespace, functor, args, annotations]; a three-element list leaves the
// namespace out; only literals split. Expected output: Jason 3.3.2's
!start.
+!start <-
    p(1,q(2))[b,a] =.. U1; .print(U1);
    U2 =.. [default, f, [1, 2], [x]]; .print(U2);
    abc =.. U3; .print(U3);
    ~n(1) =.. U4; .print(U4);
    U5 =.. [~m, [a], []]; .print(U5);
    g(1)[k] =.. [F, A, N]; .print(F, " ", A, " ", N);
    g(2) =.. [NS, F2 | R]; .print(NS, " ", F2, " ", R);
    U6 =.. [h, [1]]; .print(U6);
    U7 =.. ["str", [x], [y]]; .print(U7);
    if ([1,2] =.. U8) { .print(U8) } else { .print(list_no) };
    if ("str" =.. U9) { .print(U9) } else { .print(string_no) };
    if (3 =.. U10) { .print(U10) } else { .print(number_no) };
    if (p(1) =.. [default, p, [2], []]) { .print(yes) } else { .print(mismatch_no) }.
