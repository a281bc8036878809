price(apple, 3).
price(pear, 2).
price(fig, 9).
cheap(F) :- price(F, P) & P < 3.
