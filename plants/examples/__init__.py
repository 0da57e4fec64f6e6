"""Example plants to start a plant of your own from, shipped with acjax: a hanging pendulum
(``plants.examples.hanging:HANGING``), a nonlinear plant that declares ranges for P only."""
