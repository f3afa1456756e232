# The paper's study on a second draw of 50 scenarios (make reproduction): how much the tables
# move from one scenario draw to the next. Keys not given here keep the paper's values.
scenarios:
  seed: 1                           # root seed (the paper's set is seed 0)
