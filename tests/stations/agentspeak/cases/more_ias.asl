// more of Jason's standard library
p(1). p(2). q(1).
!start.
+!start <-
    if (.ground(f(a)) & not .ground(f(_)) & .atom(a) & .number(2.5) & .string("s") & .list([]) & .literal(p(1))) { .print("type tests ok") };
    .min([3, 1, 2], Min); .max([3, 1, 2], Max); .print(Min, " ", Max);
    .reverse([1, 2, 3], R); .reverse("abc", RS); .print(R, " ", RS);
    .delete(b, [a, b, c, b], D); .print(D);
    .union([c, a], [b, a], U); .intersection([a, b, c], [c, a, d], I); .difference([a, b, c], [b], Df); .print(U, I, Df);
    .abolish(p(_)); .findall(X, p(X), L); .print("after abolish: ", L).
-p(X) <- .print("-p(", X, ")").
