"""NarRob agent: a storytelling humanoid robot (SoftBank Pepper), simulated in MuJoCo.

The package is a library first; ``narrob`` (``narrob_agent.cli``) is a thin command line
over it. Subpackages: ``robot`` (the robot interface and the MuJoCo Pepper), ``gestures``
(skeleton frames to joint angles), ``ontology`` (the OWL gesture knowledge base),
``narrate`` (story annotation), ``dialogue`` (the S-AIML engine) and ``tui``.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
