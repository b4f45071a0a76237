"""Drawings: the one place where epiopt meets matplotlib.

=====================================  ====================================================
:mod:`epiopt.plotting.servo`           a closed-loop run from above
                                       (:func:`~epiopt.plotting.servo.plot_trajectory`) and
                                       as an animated GIF with both camera views
                                       (:func:`~epiopt.plotting.servo.animate_result`)
:mod:`epiopt.plotting.animation`       a recorded path as an animated GIF: the robot from
                                       above with its field of view beside the rendered
                                       camera image (:func:`~epiopt.plotting.animation.animate_run`)
:mod:`epiopt.plotting.estimate`        an epipole estimate in both views: contours,
                                       epipolar tangents, epipoles (the paper's Fig. 6, 7,
                                       19 style)
:mod:`epiopt.plotting.lines`           the shared geometry of drawing: the epipolar line
                                       through a point, a line clipped to the image, the
                                       drawn tangent segment, an object's outline from
                                       above
=====================================  ====================================================

Each module computes what it draws with numpy and imports matplotlib only inside the
functions that draw, so importing them (and everything below them in the package) does
not need matplotlib. The modules are imported by name; this package imports none of
them.
"""
