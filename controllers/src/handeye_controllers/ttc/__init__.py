"""Time-to-contact visual servoing (thesis chapter 5): the interpolator, the criterionator
and the learning controller that lands an eye-in-hand camera on an object."""
