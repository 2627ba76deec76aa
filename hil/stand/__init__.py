"""The stand and its loop.

Assembly, the control loop, the force loop, the safety supervisor, the one safe stop, the supply
rule, the controller's watchdog, the profiles, host-side sensor faults, a user's session and the
emulators served to outside clients.
"""
