"""A planner that breaks the planner contract in the way its first argument names.

Used by the fork backend's fault tests as a real child process:
    misbehaving_planner.py MODE DOMAIN PROBLEM NAME --format lisp
"""

import os
import signal
import subprocess
import sys
import time

mode = sys.argv[1]
if mode == "exit3":
    print("something went wrong", file=sys.stderr)
    sys.exit(3)
elif mode == "garbage":
    print("<html>this is not a plan</html>")
elif mode == "hang":
    time.sleep(1000)
elif mode == "hang-with-child":
    # A grandchild that would outlive a careless kill of the direct child only.
    subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1000)"])
    time.sleep(1000)
elif mode == "flood":
    line = "(!MOVE ROBOT1 NODE1 NODE6) " * 40 + "\n"
    while True:
        sys.stdout.write(line)
elif mode == "segfault":
    os.kill(os.getpid(), signal.SIGSEGV)
elif mode == "wrong-exit":
    print("NIL")
    sys.exit(0)
