"""MuJoCo scene builder (Panda + cabinet + elastic bands) and a simulator node that speaks the Franka driver's topics."""
